"""Drawing the synthetic world with OpenCV: a pinhole camera, shaded primitives, people,
held objects, street clutter, and the camera's imperfections (paper section III).

Geometry is 3-D (metres) until the last moment: a :class:`Camera` projects points to
pixels, bodies and objects become lists of :class:`Prim` (2-D capsules, discs, ellipses,
polygons with their depth), and :func:`draw_parts` paints them back to front with a
three-tone shading that follows the light direction, so limbs look like tubes and the
torso like a volume.  All drawing is anti-aliased and sub-pixel (cv2 ``shift``), and
deterministic for a given random generator.

The package, one concept a module: :mod:`.camera` (:class:`Camera`, :class:`Placement`),
:mod:`.raster` (:class:`Prim`, :class:`Part`, :func:`draw_parts`, visibility), :mod:`.person`
(body, head and held objects as primitives), :mod:`.scenery` (street and indoor
backdrops) and :mod:`.effects` (shadows, blur, noise, gain).
"""
from .camera import Camera, Placement
from .effects import camera_effects, shadow_band
from .person import PersonView, body_parts, box_corners, head_parts, object_parts
from .raster import Part, Prim, draw_parts, draw_prim, parts_extent, point_covered, shift_parts, visibility
from .scenery import draw_car, indoor_background, street_background

__all__ = ["Camera", "Placement", "camera_effects", "shadow_band", "PersonView", "body_parts", "box_corners",
           "head_parts", "object_parts", "Part", "Prim", "draw_parts", "draw_prim", "parts_extent", "point_covered",
           "shift_parts", "visibility", "draw_car", "indoor_background", "street_background"]
