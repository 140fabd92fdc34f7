# Lander domain: seeding, scenario, Box2D physics and snapshots, options, and the Domain interface.
set(DEMPREF_LANDER_TESTS gym_seeding lander_scenario lander_world box2d_snapshot lander_options lander_domain)
foreach(unit ${DEMPREF_LANDER_TESTS})
  dempref_add_test(${unit}_test SOURCES ${unit}_test.cpp LIBS dempref::lander Threads::Threads
                   LABELS lander TIMEOUT 120)
endforeach()
