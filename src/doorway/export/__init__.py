"""Export: the plan, a simulated run, the robot and the world as files the robotics toolchain reads.

* :mod:`.replay` -- one time line of base pose, arm joints, door angle and contacts, built from a
  plan or recorded from a simulation; every writer below reads it.
* :mod:`.frames` -- the TF tree (map -> base_link -> arm links -> gripper, map -> door hinge ->
  panel) from the robot description, with numpy only.
* :mod:`.robot_files` -- the robot as URDF (with visual and collision geometry) and MJCF, the
  world as a MuJoCo scene file.
* :mod:`.recording` -- ROS 2 messages in an MCAP file (extra ``doorway[ros]``).
* :mod:`.animation` -- a top-down GIF of a plan.
* :mod:`.static_view` -- a self-contained HTML 3-D replay; :mod:`.viewer` the live viser one.

Nothing here is imported by the planner or the simulation; the optional libraries are imported
inside the functions that need them.
"""
