"""Adj-Net: a DETR-style detector with the adjacency head of DUQIM-Net (eqs. 5-6)."""
