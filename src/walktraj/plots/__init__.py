"""Plotting helpers, one module per chapter, so that notebooks stay thin.

Every function takes computed results (never loads data itself), draws on a given or new
matplotlib axes, and returns the figure. Titles name the walk and the method.
"""
