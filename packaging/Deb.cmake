# The Debian package, made by CPack's DEB generator from the install() rules
# (bash scripts/package.sh). Depends come from dpkg-shlibdeps on the binaries,
# plus what the binaries cannot show: systemd (the maintainer scripts'
# systemd-sysusers and systemd-tmpfiles) and procps (the unit's ExecReload=
# /bin/kill, which a minimal system lacks).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME tensorcal)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "tensorcal maintainers <tensorcal@example.org>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
  "acquisition and calibration for magnetic gradient tensor rigs")
# The extended description; CPack puts the summary above it as the synopsis.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "tensorcal collects posture sets from a rig of four triaxial fluxgate sensors
on a planar cross (a USB ADC card, a rotation platform, a proton
magnetometer), estimates the cross's 48 error parameters, and streams
calibrated fields and gradient tensors, each with its position.
.
This package holds the tensorcald daemon and its systemd unit, the tensorcal
command, the manual pages, example configurations and a Python client wheel.")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # tensorcal_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd, procps")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_CURRENT_SOURCE_DIR}/conffiles ${CMAKE_CURRENT_SOURCE_DIR}/postinst
  ${CMAKE_CURRENT_SOURCE_DIR}/prerm ${CMAKE_CURRENT_SOURCE_DIR}/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
# Installed with DESTDIR, so that systemd/'s install of /etc/tensorcal lands in
# the package and never on the machine that builds it.
set(CPACK_SET_DESTDIR ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_INSTALL_DEFAULT_DIRECTORY_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE
  GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
include(CPack)
