"""SSP: read a system from an .ssp/.ssd, write one to an .ssp that cosot, FMPy and libcosim run.

Read (SSP 1.0 and 2.0; 2.0 keeps the SSP1 namespace URIs and says ``version="2.0"``):

* an .ssp (zip: SystemStructure.ssd, resources/*.fmu, *.ssv) or a bare .ssd
  whose sources are relative to it; .ssp archives are extracted into a
  content-addressed cache folder that outlives the process (see ``ssp_xml``);
* FMU components (``application/x-fmu-sharedlibrary``, co-simulation, FMI 2.0
  or 3.0), with connectors named like FMI variables (``u[2]`` is element 2 of
  port ``u``: an FMI 2.0 structured scalar or an element of an FMI 3.0 array);
* connections, traced through nested sub-systems, which are flattened (a
  component ``gain`` in system ``sub`` becomes ``sub_gain``);
* parameter bindings, inline or from .ssv files, with prefixes and SSP's
  precedence; Real/Float32/Float64 values, SSP 2.0 array values as lists;
  a value bound on a system connector sets the inputs it feeds when no
  component output drives them;
* DefaultExperiment start/stop; the macro step from cosot's ``org.cosot``
  annotation, else OMSimulator's FixedStepMaster ``stepSize``, else libcosim's
  ``com.opensimulationplatform`` FixedStepAlgorithm ``baseStepSize``, else
  FMPy's default of 1/100 of the run (a caller's ``run(step=...)`` overrides
  all); a component's step from cosot's annotation, else libcosim's StepSizeHint;
* events (plug/unplug/set when a condition turns true) from cosot's
  ``org.cosot`` annotation, as ``write_ssp`` writes them.

Written (``write_ssp``, see ``ssp_write`` for what goes where and why): FMI 2.0
and 3.0 components (``fmi=2`` takes the FMI 2.0 build of every cosot entity),
scalar connections, an output connector per recorded signal, connector units
with their SI definitions, parameters and input start values (a parsecmd's
values included) as ParameterBindings and as resources/parameters.ssv for
FMPy, the macro step for OMSimulator and libcosim, cosot's settings and
events in ``org.cosot``. Other tools ignore the events; FMPy's SSP runner and
libcosim load FMI 1.0/2.0 components only.

Refused with a one-line ConfigError naming the file (and line): DOCTYPE/ENTITY
declarations, archive entries or sources that leave the package, missing
resources, unknown connectors or elements, connection transformations,
parameter mappings (.ssm), signal dictionaries, nested SSD/SSP components,
Model Exchange, non-Real parameters; on export: FMI 1.0 FMUs, non-Real
connections or values, an event ``set`` of a variable the FMU lacks or of a
non-number, a ``parsecmd`` without a command parser for its model, ``fmi=2``
for a component given by path whose FMU is FMI 3.0.
Not read: units and unit conversions (cosot compares the FMUs' own units),
geometry, metadata, variants.
"""

from __future__ import annotations

from .ssp_read import read_ssp
from .ssp_write import write_ssp

__all__ = ["read_ssp", "write_ssp"]
