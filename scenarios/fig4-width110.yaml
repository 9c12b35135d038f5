# The paper's Fig. 4 b1-b3: the rock's top 110 m wide, three heights. Toe (45 m) and back face
# (180 m) stay, so the front face steepens with the height: slope = atan(h / 25 m). Every variant
# computes its own stream (coupled both ways with the air); the variants share the seed.
extends: kegon-falls.yaml
name: fig4-width110
output: {every: 1.0, rerun: false,
         record: [terrain, atmosphere, stream, cloud, measures, spray.spray_count, spray.spray_drag, spray.droplet_water]}
sweep:
  mode: zip
  parameters:
    components.terrain.params.rock.height: [20.0, 40.0, 60.0]
    components.terrain.params.rock.slope_deg: [38.66, 57.99, 67.38]
