"""epg.sim — the electromechanical planetary-gear simulator (see README and MODEL.md)."""
