"""The operator console: a local web application to run the plant with the agent, the PI
controller or by hand (``npprl console``)."""
