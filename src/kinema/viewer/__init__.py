"""The viewer: an interactive BVH window (``kinema view``) and a headless renderer (``kinema render``).

It sits at the edge of kinema: the core never imports it. The pure parts
(:mod:`.camera`, :mod:`.playback`, :mod:`.scene`, :mod:`.state`) need only NumPy;
:mod:`.renderer` draws with moderngl into a window (:mod:`.app`, glfw) or an
offscreen framebuffer (:mod:`.offscreen`, EGL).
"""
