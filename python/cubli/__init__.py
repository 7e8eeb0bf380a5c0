from cubli._cubli import *  # noqa
