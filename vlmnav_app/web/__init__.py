"""The web shell under every browser front end (the console, the replay, a study, the lab's tabs):
serving, access and origin checks, session cookies and client scopes, the GUI guard, safe text
(the one way outside text reaches viser's markdown), the 3D scene view, image helpers, the
per-client session host, and the one module that touches viser's internals (viser_internals.py).
It knows no front end: each builds its page on these pieces."""
