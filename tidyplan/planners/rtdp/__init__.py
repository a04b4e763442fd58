"""planners/rtdp"""
