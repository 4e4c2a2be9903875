"""The terms of the door NLP: :mod:`.equations` holds the paper's symbolic equations."""
