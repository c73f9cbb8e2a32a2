# Vehicle-centred local maps that the dynamics network sees (paper III-B, IV):
# an RGB layer and four height layers (min, max, mean, std) plus a validity mask.
#
# Layout: every layer is a C-ordered (row-major) array of `height` rows by `width`
# columns; row i covers y in [origin.y + i*resolution, origin.y + (i+1)*resolution) and
# column j covers x likewise, both in the map frame given by `origin` (a pose in
# header.frame_id). A numpy view needs no per-element copy:
#   np.frombuffer(msg.heights, np.float32).reshape(4, height, width)
#   np.frombuffer(msg.rgb, np.uint8).reshape(height, width, 3)

uint8 LAYER_MIN=0
uint8 LAYER_MAX=1
uint8 LAYER_MEAN=2
uint8 LAYER_STD=3

std_msgs/Header header

# Cell size in metres.
float32 resolution
# Pose of the corner of cell (row 0, column 0) in header.frame_id.
geometry_msgs/Pose origin
# Number of columns (along the map x axis) and rows (along the map y axis).
uint32 width
uint32 height

# (height, width, 3) rgb8 colour of the cell.
uint8[] rgb
# (4, height, width) float32 heights in metres, layers in the order LAYER_MIN..LAYER_STD.
float32[] heights
# (height, width) 1 where the cell holds at least one observation, else 0.
uint8[] valid
