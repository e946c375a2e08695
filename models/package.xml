<?xml version="1.0"?>
<package format="2">
  <name>tbz_drake_models</name>
  <version>0.1.0</version>
  <description>Arm, target and stand models of tbz_drake, written for this project.</description>
  <maintainer email="tbz-drake@example.org">tbz_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
