"""The lab's browser part: four tabs of the console's left panel (Compare, What if, Explain, Be
the VLM) that draw the lab's logic (vlmnav_app/lab) with the web shell's pieces (vlmnav_app/web).
The console builds them (`tabs.LabTabs(app)`); nothing here imports the console."""
