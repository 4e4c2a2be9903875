"""Planning: the door NLP from its model to a verified plan, one module per concept, in order.

- :mod:`.model`: the coupled robot-door kinematics (paper eq. 1), Euler and exact steps;
- :mod:`.formulation`: the paper's and the robust variants of each part of the NLP, weights;
- :mod:`.terms`: the NLP's costs and constraints as named term records;
- :mod:`.problem`: the structure of a scene's NLP and which terms it has;
- :mod:`.transcription`: the stage-wise template of a structure, the numbers of a scene;
- :mod:`.codegen`: stage derivatives mapped over the horizon, compiled to C and cached;
- :mod:`.solvers`: the IPOPT and Fatrop backends;
- :mod:`.guess`: the straight-line and the three-phase initial guesses;
- :mod:`.planner`: ``plan()`` and its cascade of attempts.

The files a compiled NLP follows from (with its structure: the terms, the template, the
model, not the guess or the cascade) key the compile cache
(:data:`doorway.planning.codegen.PLANNING_SOURCES`).
"""
