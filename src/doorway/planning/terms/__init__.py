"""The terms of the door NLP, one module per concept.

- :mod:`.base`: what a term is (:class:`~.base.Term`, :class:`~.base.Param`), the stage symbols
  a term is written in (:class:`~.base.Stage`) and the :class:`~.base.Problem` collecting terms;
- :mod:`.equations`: the paper's symbolic equations (handle position, C_manip, closest point,
  clearance), shared by the terms;
- :mod:`.motion`: dynamics, start pose, the door's range, the omni speed, the duration;
- :mod:`.clearance`: the footprint's covering discs against panel, walls and discs; the bounds;
- :mod:`.grasp`: reach (penalty or hard annulus) and the planar arm model;
- :mod:`.costs`: effort, time, the terminal cost or goal box.

Which of them an NLP has is decided by :func:`doorway.planning.problem.problem_for`.
"""
