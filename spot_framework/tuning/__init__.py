"""Design-space exploration: Pareto fronts, ADRS, hypervolume, and the explorers."""
