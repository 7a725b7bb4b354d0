"""Clustered frontier goal selection (Mihalik et al. 2022) and baseline strategies."""
