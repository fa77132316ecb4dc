"""Starting YADE: the one launcher (``launch.process.run_script``), the loopback wrapper every YADE
process and yade-batch runs under (``launch.loopback``), and a check of what a process tree listens on.
"""
