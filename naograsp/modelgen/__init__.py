"""Generators of the files naograsp ships: ``nao_xml`` writes ``scenes/nao.xml`` from the robot's
facts (``python -m naograsp.modelgen.nao_xml``) with ``mjcf``'s writer. Text only: nothing here
imports the simulator."""
