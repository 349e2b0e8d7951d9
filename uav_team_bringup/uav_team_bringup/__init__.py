"""Bring-up of a UAV team: team file (teamfile), planner (planner), restart policy (supervision), supervisor."""
