"""Starting a stack run: stack.run / stack.start (the one way), run_stack (make run), robot builds, the stand-in controller, the rogue node."""
