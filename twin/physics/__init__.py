"""Physics of the string's bit end and surroundings: bit-rock laws, effects, model descriptions."""
