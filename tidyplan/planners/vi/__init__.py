"""planners/vi"""
