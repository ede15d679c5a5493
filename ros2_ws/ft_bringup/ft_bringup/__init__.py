"""Scenarios, the direct and graph runners, the ft command line, MCAP recorder and player.
"""
