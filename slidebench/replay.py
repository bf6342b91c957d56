"""`python -m slidebench.replay PATH.mcap --episode N --out clip.mp4`: render a recorded episode.

The command the recordings are documented with; the implementation lives in
`slidebench.record.replay` beside the reader (restore each recorded physics state, render offscreen
with EGL, shadows off).
"""

import sys

from slidebench.record.replay import main

if __name__ == "__main__":
    main(sys.argv[1:])
