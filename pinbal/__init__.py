"""pinbal: optimal-control balance of jointed bodies (Atkeson & Stephens 2007)."""
