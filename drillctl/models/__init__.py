"""Kinematic models of the tool (eqs 2-9) and the open-loop comparison of Fig 3."""
