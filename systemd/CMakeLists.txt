# systemd/: the unit, udev rule, sysusers and tmpfiles snippets; cmake --install
# puts them in place.
include(GNUInstallDirs)
configure_file(tensorcald.service.in ${CMAKE_CURRENT_BINARY_DIR}/tensorcald.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tensorcald.service DESTINATION lib/systemd/system)
install(FILES 60-tensorcal.rules DESTINATION lib/udev/rules.d)
install(FILES tensorcal.sysusers DESTINATION lib/sysusers.d RENAME tensorcal.conf)
install(FILES tensorcal.tmpfiles DESTINATION lib/tmpfiles.d RENAME tensorcal.conf)
# The config goes where the unit reads it, systemd's ConfigurationDirectory=
# /etc/tensorcal (also tensorcald's default --config), whatever the prefix:
# GNUInstallDirs would put it in /usr/local/etc for /usr/local, where systemd
# never looks. An existing one is the operator's and is kept; the example is
# also in the doc folder.
install(FILES ${PROJECT_SOURCE_DIR}/config/tensorcal.toml DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
install(CODE "
  if(EXISTS \"\$ENV{DESTDIR}/etc/tensorcal/tensorcal.toml\")
    message(STATUS \"Kept: \$ENV{DESTDIR}/etc/tensorcal/tensorcal.toml\")
  else()  # file(INSTALL) adds DESTDIR itself
    file(INSTALL \"${PROJECT_SOURCE_DIR}/config/tensorcal.toml\" DESTINATION /etc/tensorcal)
  endif()")
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
