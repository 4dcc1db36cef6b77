%YAML:1.0
---
# Module 2, the 2D thread tracer (the paper's Algorithm 1; docs/reconstruction.md).
# Every key is required and checked at start-up. Pixel quantities are given
# at scale.reference_width_px and scale with the image width, so the same
# file serves a 1280x720 stereo camera and a 640x480 endoscope; where the
# thread is wider than a pixel or two, areas, the erase corridor and the
# centring window also grow with its measured width.
mask:
  # Probability x 255 at or above which a pixel is thread (0.3, as the
  # authors' tracer).
  probability_threshold: 77
  # Connected components smaller than this many pixels of a one-pixel
  # thread are removed (a wider thread: proportionally more).
  min_component_area_px: 6
  # Tracing stops when less mask than this remains.
  min_remaining_px: 12
  # More detected pixels than this is a broken detection: the frame fails.
  max_mask_pixels: 20000
scale:
  reference_width_px: 1032
local:
  # Step lengths tried, smallest valid first (0 disables a slot). Half the
  # authors' 12/18/24/32 px: the simulated thread curls in loops of 10-20 px
  # that longer steps cut across (docs/reconstruction.md).
  step_length_1_px: 6
  step_length_2_px: 9
  step_length_3_px: 12
  step_length_4_px: 18
  # Directions: +-fan_half_angle_deg around the heading in fan_step_deg
  # steps; all round in first_step_deg steps for a segment's first step.
  fan_half_angle_deg: 90
  fan_step_deg: 2
  first_step_deg: 4
  # A step is valid when at most this fraction of its samples is off the
  # mask (and its end is on it).
  samples_per_step: 10
  max_off_mask_fraction: 0.3
  # A sample is on the mask within this many pixels of a mask pixel.
  support_radius_px: 1
  # A path may not re-enter its explored squares, except straight across
  # (the authors' squares are 20 px; halved with the steps).
  explored_cell_px: 10
  crossing_max_turn_deg: 20
  crossing_min_angle_deg: 30
  # Score: coverage of the mask (in boxes of this side, the authors') minus
  # turn_weight x mean squared change of direction (radians).
  coverage_box_px: 10
  turn_weight: 5
  # Beam search: candidate paths kept per step, branches per path.
  beam_width: 4
  branches_per_path: 3
  branch_separation_deg: 10
  end_prune_px: 3
  # The mask is erased within this distance of a traced segment.
  erase_radius_px: 3
merge:
  # Segments are joined by lowest cost = (gap / first step length + 1/4) x
  # (1 + turn_weight x (bend^2 + turn at each end^2)), radians; never
  # across more than max_gap_px, nor bending more than max_turn_deg (up to
  # 180 degrees where the ends nearly touch: a sharp corner, a hairpin).
  max_gap_px: 160
  max_turn_deg: 60
  turn_weight: 1
  end_direction_px: 24
  # After merging, a piece left out of the thread (at least
  # rejoin_min_length_px long, not a loop) whose end lies within
  # rejoin_max_gap_px of an end of the thread joins it there at any bend,
  # when the two ends are each other's nearest approach: the thread went out
  # of sight (under a tool, over the pad's edge) and came back round a turn
  # the gap hides. A false line crossing next to the end comes closer in its
  # middle and is not joined. 0 turns this off.
  rejoin_max_gap_px: 48
  rejoin_min_length_px: 24
  # Where an end of the thread joins the inside of another strand (a
  # T-join), the short side beyond the junction (the stub) is dropped,
  # unless it is one piece at most stub_excursion_max_px long: then the
  # thread runs out along it and back. Such a stub is thread the path
  # passes twice: a hairpin whose two sides are one line in the image, or
  # where the thread dives into the tissue at the wound. 0: always dropped.
  stub_excursion_max_px: 60
  # A piece at an end of the thread shorter than trim_gap_ratio x the gap
  # across which it was joined, at a turn of more than trim_min_turn_deg
  # (of the join against either end), is dropped: a speck (a scrap of a
  # small loop or a hairpin's tip, a false detection on the pad's edge).
  # A join that runs straight on keeps its piece: the thread seen beyond an
  # occluder. 0 turns this off.
  trim_gap_ratio: 1.5
  trim_min_turn_deg: 30
output:
  # The ordered trace: a point every spacing_px (image pixels, not scaled),
  # each centred on the ridge of the probability map within the window.
  spacing_px: 1.5
  centre_window_px: 2
caps:
  # Hard bounds on the work of one image (bench: tracer worst case).
  max_segments: 16
  max_steps_per_half: 192
  max_step_probes: 160000
