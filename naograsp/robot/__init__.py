"""The robot as a controller sees it: the interface (``interface``, ALMotion / ALVideoDevice
shaped), the realism profiles (``realism``), the NAOqi postures (``postures``) and Nao's published
facts (``nao_model``: joints, limits, speeds, masses, cameras, hand). No simulator import; the
generator of scenes/nao.xml is ``naograsp.modelgen``."""
