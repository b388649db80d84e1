"""Generic numerics for trajectory optimization: box-DDP and its backward-pass QP. No robotics here."""
