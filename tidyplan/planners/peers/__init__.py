"""planners/peers"""
