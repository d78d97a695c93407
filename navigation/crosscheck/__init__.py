"""Cross-checks of the navigation engine against an existing engine (MuJoCo's flex rod).

Test and benchmark code only: ``mujoco`` is a test extra, imported lazily by
:func:`navigation.crosscheck.mujoco_flex.mujoco_push_run`, never needed at run time.
"""
