site_name: drill-twin
site_description: Real-time streaming digital twin of a rotating drill string (torsional stick-slip)
docs_dir: docs
# `make docs` builds into ./site (gitignored); `make test` builds it with --strict.
site_dir: site

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Physics:
      - Rig and model: rig-and-model.md
      - Laws and effects: laws-and-effects.md
      - Effect plug-ins: plugins.md
      - Simulator: simulator.md
      - Modes: modes.md
      - Stability map: stability-map.md
      - Benchmark: benchmark.md
  - Data plane: data-plane.md
  - The twin: twin.md
  - Alerts: alerts.md
  - Diagnosis: diagnosis.md
  - Python API and exports: api.md
  - Fleet batch runs: fleet.md
  - Foreign corpus: corpus.md
  - At the rig:
      - Feeding a rig: acquisition.md
      - Running at the rig: running.md
      - Deployment and security: deployment.md
      - Reliability: reliability.md
  - Package layout: layout.md

# The measured tables are included into the pages, not pages of their own; the scripts
# that write them and the hook are no part of the site.
exclude_docs: |
  results/
  hooks/

hooks:
  - docs/hooks/layout.py

# Broken links and anchors fail the strict build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # `--8<-- "bench_sim.md"` includes docs/results/bench_sim.md; a missing file fails
      base_path: [docs/results]
      check_paths: true
