"""The `rnrnav` command line: thin mains over the library functions of recorders/workbench/analyses."""
