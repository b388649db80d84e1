"""The paper's bodies as URDF files (installed as pinbal.urdf)."""
