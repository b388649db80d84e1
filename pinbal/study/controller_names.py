"""The controllers of a push's closed loop (``pinbal.study.one_push``) by name, for the commands'
options to list without loading the dynamics."""

CONTROLLERS = ("ddp", "lqr", "library", "library_loo")
LIBRARY_CONTROLLERS = ("library", "library_loo")  # the nearest-knot policies of a trajectory library on disk
