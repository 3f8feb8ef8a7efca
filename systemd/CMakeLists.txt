# systemd/: the unit, udev rule, sysusers and tmpfiles snippets; cmake --install
# puts them in place.
include(GNUInstallDirs)
configure_file(tensorcald.service.in ${CMAKE_CURRENT_BINARY_DIR}/tensorcald.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tensorcald.service DESTINATION lib/systemd/system)
install(FILES 60-tensorcal.rules DESTINATION lib/udev/rules.d)
install(FILES tensorcal.sysusers DESTINATION lib/sysusers.d RENAME tensorcal.conf)
install(FILES tensorcal.tmpfiles DESTINATION lib/tmpfiles.d RENAME tensorcal.conf)
install(FILES ${PROJECT_SOURCE_DIR}/config/tensorcal.toml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/tensorcal)
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
