# Guarded: the log writer's child process (multiprocessing "spawn") imports this module too.
if __name__ == "__main__":
    import sys

    from pipeline.client import run_on_server

    status = run_on_server()  # a warm server for this code runs it, if one is running
    if status is not None:
        sys.exit(status)
    from pipeline.app import entry

    entry()
