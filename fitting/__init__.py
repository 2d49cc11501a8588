"""The fitting layer (recovering N, N0/k and σ from measured λ and A) lives here; see issue 4."""
