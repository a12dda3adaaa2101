"""Read voltage traces from the files data-acquisition systems write.

Formats (sniffed from the content; a file name's extension is only a hint):

=========  =====================================================  ==========================
format     content                                                sample rate from
=========  =====================================================  ==========================
``csv``    one voltage column, or time + voltage(s); header or     the time column, else the
           not; ``,`` ``;`` tab or blanks (``;``/tab with          caller
           decimal commas too)
``npy``    a 1-D array, or 2-D with channels along the short axis  the caller
``npz``    named arrays (``voltage``...), rate as a scalar         ``sample_rate_hz``/``fs``/
                                                                   ``dt``/a time array
``wav``    PCM (8/16/24/32 bit) or float (32/64 bit), channels     the header
``mat``    MATLAB v5 (scipy) or v7.3 (HDF5, h5py) variables        ``fs``-like variable, ``dt``,
                                                                   a time vector
``tdms``   NI TDMS channels ``group/channel``                      ``wf_increment``
``hdf5``   datasets (paths ``group/name``)                         ``sample_rate_hz``/``fs``/
                                                                   ``wf_increment``/``dt``
                                                                   attributes or datasets
=========  =====================================================  ==========================

A float32 signal stays float32 (an NPY file read from a path is memory-mapped,
so a 40 s, 102.4 kHz trace is not copied at all; a WAV file is decoded once into
memory by libsndfile, as float32 unless it holds doubles, except a plain RIFF file of
32-bit float samples, the form the simulator writes, whose data chunk numpy reads as
libsndfile would, without importing it). Integer samples
(PCM WAV, integer arrays of any format) carry no volts: they are read as
fractions of full scale (``x / 2**(bits - 1)``, unsigned ``x / 2**bits``), as
float32 (<= 16 bit) or float64, and the trace is flagged
``full-scale-units`` unless the caller gives ``scale_v`` (volts at full scale).

Before decoding, every header's claim is checked (:mod:`diagnostics.trace_checks`):
more than ``max_bytes`` decoded (default 1 GiB) is refused with
:class:`~diagnostics.errors.TraceTooLargeError`, fewer data than the header
says with :class:`~diagnostics.errors.TruncatedTraceError`, a CSV line of more
than 1024 columns with the former. Time columns are read in the unit their
name gives (``Time [ms]``, ``t_ms``, ``time_us``); a unitless time axis whose
rate is implausible is read in ms or us only when the caller's sample rate says
so, else refused. Sample rates outside 1 kHz - 10 MHz are refused
(:class:`~diagnostics.errors.SampleRateRangeError`). CSV tables are parsed by
pandas' C reader (imported only for CSV files).

One private module per format (``_csv``, ``_npy`` for NPY and NPZ, ``_wav``,
``_mat``, ``_tdms``, ``_hdf5``) and one per shared step (``_sniff``,
``_source``, ``_names``, ``_rates``, ``_channels``); :func:`read_trace` in
``_read`` dispatches to them, importing a format's module when that format is first read.
"""

from diagnostics.readers._read import read_trace
from diagnostics.readers._sniff import sniff_format
from diagnostics.readers._trace import TRACE_FORMATS, Trace, TraceFormat

__all__ = ["TRACE_FORMATS", "Trace", "TraceFormat", "read_trace", "sniff_format"]
