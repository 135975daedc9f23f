"""Priority-aware line-of-sight mission planning for an emergency-response UAV."""
