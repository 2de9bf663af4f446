"""epg.sim — the electromechanical planetary-gear simulator (see README and docs/model.md)."""
