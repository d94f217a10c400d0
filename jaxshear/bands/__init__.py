"""The band of one field: the min-plus transfer-matrix sweep and backtrack (square and
tilted lattices), the hierarchical lattice's recursion, and the Gibbs band at T > 0."""
