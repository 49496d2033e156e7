"""SSP: read a system from an .ssp/.ssd, write one to an .ssp that other SSP tools run.

Supported (SSP 1.0 and 2.0; 2.0 keeps the SSP1 namespace URIs and says
``version="2.0"``):

* an .ssp (zip: SystemStructure.ssd, resources/*.fmu, *.ssv) or a bare .ssd
  whose sources are relative to it; .ssp archives are extracted into a
  content-addressed cache folder that outlives the process (see ``ssp_xml``);
* FMU components (``application/x-fmu-sharedlibrary``, co-simulation), with
  connectors named like FMI variables (``u[2]`` is element 2 of port ``u``);
* connections, traced through nested sub-systems, which are flattened (a
  component ``gain`` in system ``sub`` becomes ``sub_gain``);
* parameter bindings, inline or from .ssv files, with prefixes and SSP's
  precedence; Real/Float32/Float64 values, SSP 2.0 array values as lists;
  a value bound on a system connector sets the inputs it feeds when no
  component output drives them;
* DefaultExperiment start/stop; the macro step from cosot's ``org.cosot``
  annotation, else OMSimulator's FixedStepMaster ``stepSize``, else FMPy's
  default of 1/100 of the run (a caller's ``run(step=...)`` overrides all).

Refused with a one-line ConfigError naming the file (and line): DOCTYPE/ENTITY
declarations, archive entries or sources that leave the package, missing
resources, unknown connectors or elements, connection transformations,
parameter mappings (.ssm), signal dictionaries, nested SSD/SSP components,
Model Exchange, non-Real parameters, events on export, FMI 3.0 on export.
Not read: units and unit conversions (cosot compares the FMUs' units),
geometry, metadata, variants.
"""

from __future__ import annotations

from .ssp_read import read_ssp
from .ssp_write import write_ssp

__all__ = ["read_ssp", "write_ssp"]
