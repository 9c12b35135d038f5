# The paper's Fig. 4 a1-a3: the rock's front face at 60 degrees, three heights. The rock keeps its
# footprint (toe at 45 m, back face at 180 m), so its top narrows as it grows: width = 135 - h/tan 60.
# The stream and the cloud are coupled both ways (the curtain drags the air), so every variant
# computes its own stream; the variants share the seed.
extends: kegon-falls.yaml
name: fig4-slope60
output: {every: 1.0, rerun: false,
         record: [terrain, atmosphere, stream, cloud, measures, spray.spray_count, spray.spray_drag, spray.droplet_water]}
sweep:
  mode: zip
  parameters:
    components.terrain.params.rock.height: [20.0, 40.0, 60.0]
    components.terrain.params.rock.width: [123.45, 111.91, 100.36]
