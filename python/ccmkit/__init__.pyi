# Type stubs of the ccmkit package: the compiled module's names (_ccmkit.pyi) and the pure-Python helpers.
from ._ccmkit import *  # noqa: F401,F403
from ._ccmkit import __version__ as __version__

def system_names() -> list[str]: ...
