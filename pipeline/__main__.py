from pipeline.app import entry

entry()
