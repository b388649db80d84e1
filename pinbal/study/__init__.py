"""Studies of pushes: one push (``one_push``), its summary and files, trajectory libraries and
their policy, the reproduction of the paper and its claims, ``pinbal library``.
"""
