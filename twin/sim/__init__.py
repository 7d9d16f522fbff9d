"""Simulation of the lumped string: exact linear part, nonsmooth bit handled per step."""
