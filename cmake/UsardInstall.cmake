# FHS install: binaries in bin, default configs in /etc/usard, the systemd
# unit and udev rules in the system directories. Components let packagers
# split them.
install(TARGETS usard usarctl usar-sim usar-slam usar-eval usar-bag RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

# A system daemon reads its config from /etc whatever the prefix (usard --config defaults to it).
if(NOT DEFINED USARD_SYSCONF_DIR)
  set(USARD_SYSCONF_DIR "/etc/usard")
endif()
set(USARD_SYSTEMD_UNIT_DIR "/lib/systemd/system" CACHE PATH "Where the systemd unit goes")
set(USARD_UDEV_RULES_DIR "/lib/udev/rules.d" CACHE PATH "Where the udev rules go")

install(FILES config/sim.yaml config/sim-room.yaml config/sim-room-faults.yaml config/robot.yaml config/bench.yaml
        DESTINATION ${USARD_SYSCONF_DIR} COMPONENT config)
# sim.yaml names its scenario relative to itself.
install(DIRECTORY config/scenarios config/calibration DESTINATION ${USARD_SYSCONF_DIR} COMPONENT config)
# The unit starts usard with /etc/usard/usard.yaml; install the robot config
# under that name unless one is there already, and the robot description
# (every config names it) unless the robot's own measured one is there.
install(CODE "
  set(dest \"\$ENV{DESTDIR}${USARD_SYSCONF_DIR}/usard.yaml\")
  if(NOT EXISTS \"\${dest}\")
    # file(INSTALL) prepends DESTDIR itself.
    file(INSTALL \"${PROJECT_SOURCE_DIR}/config/robot.yaml\" DESTINATION \"${USARD_SYSCONF_DIR}\"
         RENAME usard.yaml)
  endif()
  if(NOT EXISTS \"\$ENV{DESTDIR}${USARD_SYSCONF_DIR}/robot-description.yaml\")
    file(INSTALL \"${PROJECT_SOURCE_DIR}/config/robot-description.yaml\" DESTINATION \"${USARD_SYSCONF_DIR}\")
  endif()" COMPONENT config)

configure_file(systemd/usard.service.in ${PROJECT_BINARY_DIR}/systemd/usard.service @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/systemd/usard.service DESTINATION ${USARD_SYSTEMD_UNIT_DIR} COMPONENT systemd)
install(FILES systemd/usard.sysusers DESTINATION /usr/lib/sysusers.d RENAME usard.conf COMPONENT systemd)
install(FILES udev/60-usard.rules DESTINATION ${USARD_UDEV_RULES_DIR} COMPONENT udev)
