"""Hidden Markov model bank that classifies downhole vibration from surface measurements."""

#: Classification window of a bank (and of ``drilltwin train``) unless told otherwise, s; kept here,
#: free of heavy imports, because the ``dataset`` and ``train`` command lines read it at start-up.
DEFAULT_WINDOW_S = 20.0
