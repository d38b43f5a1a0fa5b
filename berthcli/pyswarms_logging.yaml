# Given to pyswarms through its LOG_CFG variable while berth builds an optimizer: pyswarms'
# Reporter would otherwise attach a stderr handler and a ./report.log file handler to the root
# logger. An incremental configuration changes nothing.
version: 1
incremental: true
