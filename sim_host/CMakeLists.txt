# filled in by the sim_host work
