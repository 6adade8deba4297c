<?xml version="1.0" encoding="UTF-8"?>
<!-- Main-road traffic of the on-ramp scenarios (scenarios/onramp.toml, networks/README.md):
     Poisson arrivals on both lanes of main_in, desired speeds around 0.9 of the 130 km/h limit.
     No laneChangeModel: SUMO's default for the run's traffic world (SL2015 under the sublane
     model, LC2013 without), as sumo_lc's own background. SUMO draws every departure and speed
     from its seed (simulation.seed). -->
<routes>
    <vType id="main_car" vClass="passenger" length="4.6" width="1.8" accel="2.6" decel="4.5"
           sigma="0.5" tau="1.0" minGap="2.5" speedFactor="normc(0.9,0.08,0.75,1.1)"/>
    <route id="main" edges="main_in merge_lane main_out"/>
    <flow id="main_right" type="main_car" route="main" begin="0" end="3600" period="exp(0.25)"
          departLane="0" departSpeed="desired"/>
    <flow id="main_left" type="main_car" route="main" begin="0" end="3600" period="exp(0.3)"
          departLane="1" departSpeed="desired"/>
</routes>
