"""The thesis's cone (chapter 4): the cavity, the section paths, the orientation law, the clearances and the task."""
