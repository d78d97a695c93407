"""The ``plan-tip`` command line: a thin layer over plancore, anatomy and robot."""
