"""The viewer: an interactive BVH window (``kinema view``) and a headless renderer (``kinema render``).

It sits at the edge of kinema: the core never imports it. The pure parts
(:mod:`.camera`, :mod:`.playback`, :mod:`.scene`, :mod:`.state`, :mod:`.controls` (the keys'
tables, the timeline's geometry), :mod:`.overlay` (the overlay's layout), :mod:`.meshes`) need
only NumPy (and SciPy, Pillow for the glyphs);
:mod:`.renderer` keeps the OpenGL passes, with the GLSL in :mod:`.shaders` as package
files, and draws with moderngl into a window (:mod:`.app`, glfw) or an offscreen
framebuffer (:mod:`.offscreen`, EGL).
"""
