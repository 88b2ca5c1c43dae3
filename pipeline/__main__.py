# Guarded: the log writer's child process (multiprocessing "spawn") imports this module too.
if __name__ == "__main__":
    from pipeline.client import main

    main()
